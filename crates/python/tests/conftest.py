import os

# scikit-learn runs its array-API check (check_array_api_input, NumPy namespace) only with this
# set before SciPy is imported; without it the check is skipped, and we want no skip.
os.environ.setdefault("SCIPY_ARRAY_API", "1")
