"""Regenerates models/ur10/ur10.sdf from the UR10 DH parameters in drake_insert.models."""

from drake_insert.models import WriteUr10Sdf

if __name__ == "__main__":
    print(WriteUr10Sdf())
