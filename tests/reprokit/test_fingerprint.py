"""The code fingerprint of cache keys: blind to documentation, sensitive to code."""

import textwrap

import pytest

from reprokit.fingerprint import code_fingerprint, import_closure, source_fingerprint

BASE = textwrap.dedent('''
    """Module docstring."""
    import math

    SCALE = 2.0  # a comment


    def area(r):
        """Area of a disk (um^2)."""
        return math.pi * r**2 * SCALE


    class Disk:
        "One disk."

        def __init__(self, r):
            self.r = r
''')


def test_docstrings_comments_and_layout_do_not_count():
    prose = (BASE.replace('"""Module docstring."""', '"""Another text, longer."""')
             .replace("# a comment", "# another comment")
             .replace('"""Area of a disk (um^2)."""', '"""Area.\n\n    More words.\n    """')
             .replace('"One disk."', "'''\n    Now a long docstring.\n    '''")
             .replace("    return math.pi", "\n\n    return math.pi"))
    assert prose != BASE
    assert source_fingerprint(prose) == source_fingerprint(BASE)


def test_a_function_of_only_a_docstring_is_a_pass():
    a = "def f():\n    'doc'\n"
    b = "def f():\n    pass\n"
    c = "def f():\n    return 1\n"
    assert source_fingerprint(a) == source_fingerprint(b) != source_fingerprint(c)


@pytest.mark.parametrize("old, new", [
    ("SCALE = 2.0", "SCALE = 2.5"),                      # a constant
    ("math.pi * r**2", "math.pi * r**3"),                 # an operator's operand
    ("import math", "import cmath as math"),              # an import
    ("self.r = r", "self.r = -r"),                        # a method body
    ("def area(r):", "def area(r, s=1):"),                # a signature
])
def test_every_code_change_counts(old, new):
    assert old in BASE
    assert source_fingerprint(BASE.replace(old, new)) != source_fingerprint(BASE)


def test_a_string_used_as_a_value_counts():
    assert source_fingerprint("METHOD = 'RK45'\n") != source_fingerprint("METHOD = 'RK23'\n")


def test_import_closure_follows_imports_at_any_depth():
    """flowdata.datasets.generate imports sampling at module level, and sampling the solver: both
    are found; the package's __init__, imported from inside it, is kept, but its
    re-exports are not followed."""
    found = import_closure(["flowdata.datasets.generate"], ["flowdata"])
    assert {"flowdata.datasets.generate", "flowdata.datasets.sampling", "flowdata.bie.solver",
            "flowdata.vessels.straight"} <= set(found)
    assert "flowdata" in found  # from . import __version__
    assert "flowdata.vessels.curved" not in found  # re-exported by flowdata/__init__ only
    assert all(m.split(".")[0] == "flowdata" for m in found)


def test_a_facade_imported_from_outside_is_followed():
    """noisekit.study.flow imports flowdata inside a function and calls flowdata.load: the
    facade's imports are followed, so the loader's module is found."""
    found = set(import_closure(["noisekit.study.flow"], ["noisekit", "flowdata"]))
    assert {"flowdata", "flowdata.datasets.samples", "flowdata.datasets.store"} <= found


def test_code_fingerprint_is_order_free_and_names_matter():
    a = code_fingerprint(["flowdata.bie.solver", "flowdata.bie.geometry"])
    assert a == code_fingerprint(["flowdata.bie.geometry", "flowdata.bie.solver"])
    assert a != code_fingerprint(["flowdata.bie.solver"])


def test_an_unknown_module_is_an_error():
    with pytest.raises(ValueError, match="not importable"):
        code_fingerprint(["flowdata.no_such_module"])
