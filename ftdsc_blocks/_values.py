"""How this library's block functions take and give values.

Every block function here accepts its state and input either as numpy
arrays (as python-control passes them) or as Python lists of floats, and
returns a list of floats, which python-control turns into an array. Lists
are several times cheaper than small arrays: the compiled diagram
(`ftdsc_blocks.engine`) passes lists between these blocks.
"""


def _floats(v) -> list:
    """A list of the values of an array or list."""
    return v if type(v) is list else v.tolist()


def _takes_lists(sys):
    """Mark a block built here as following the list convention above."""
    sys._ftdsc_lists = True
    return sys


def _is_list_block(sys) -> bool:
    return getattr(sys, "_ftdsc_lists", False)
