import os
import sys

# Shared test builders live in tests/helpers.py.
sys.path.insert(0, os.path.dirname(__file__))
