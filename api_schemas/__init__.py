"""Wire models and shared vocabularies of the garment digitization service."""
