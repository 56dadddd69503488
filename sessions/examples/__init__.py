"""Example session archives (``.wbcs``) shipped with the package."""
