"""omniidl-generated stubs of the MCI IDL (mciscript.corba.stubgen); do not edit."""
