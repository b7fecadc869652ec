import os
import sys

HERE = os.path.dirname(os.path.abspath(__file__))
PANO_TESTS = os.path.join(os.path.dirname(HERE), "panofloor")
if PANO_TESTS not in sys.path:
    sys.path.insert(0, PANO_TESTS)  # the `synthhome` closed-form test homes
