//! PocketSphinx through Debian's libpocketsphinx (filled in by the PocketSphinx work).
