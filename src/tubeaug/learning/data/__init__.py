"""Training data: demonstration and tube-sample records, the HDF5 dataset store, the torch dataset
over it, normalisation statistics and synthetic records for tests."""
