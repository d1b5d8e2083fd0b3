"""The MCI over CORBA: the IDL of both revisions, their omniidl stubs, the
servants of `mci serve` and the client of `mci run --remote` (docs/corba.md).

The NEDO revision (rev. 20100318) speaks the language's units (mm, degree);
the JARA revision (rev. 20140205) speaks SI units (m, rad). Nothing here is
imported unless a command needs CORBA: omniORB loads only then.
"""
