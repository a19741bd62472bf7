"""``bha bench``: the production kernels timed against an in-repo baseline kernel, and against another git revision side by side."""
