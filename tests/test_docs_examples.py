"""The complete example test in docs/testing-your-controller.md is the suite's own
tests/test_user_controller_with_hil_rig.py, verbatim: the documented example runs."""

from pathlib import Path

ROOT = Path(__file__).parents[1]


def test_the_documented_example_test_is_the_one_the_suite_runs() -> None:
    doc = (ROOT / "docs" / "testing-your-controller.md").read_text()
    test = (ROOT / "tests" / "test_user_controller_with_hil_rig.py").read_text()
    assert f"```python\n{test.rstrip()}\n```" in doc
