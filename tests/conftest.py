import os

import matplotlib

matplotlib.use("Agg")  # no window, ever
os.environ.setdefault("MPLBACKEND", "Agg")
