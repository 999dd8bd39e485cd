"""The pages, installed with the package as ``backend.pages`` (see setup.py); not served."""
