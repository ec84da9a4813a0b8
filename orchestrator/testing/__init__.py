"""Test doubles that ship with the library: synthetic demonstrations for the pour job."""
