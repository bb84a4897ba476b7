import os
import warnings

import matplotlib

matplotlib.use("Agg")
os.environ.pop("DISPLAY", None)  # render tests run headless
warnings.simplefilter("default")
