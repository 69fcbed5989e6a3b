"""The repository's conftest.py: the doctests it marks slow are there to be marked."""

import ast
import doctest
import pathlib

ROOT = pathlib.Path(__file__).resolve().parent.parent


def slow_doctests() -> frozenset:
    """``SLOW_DOCTESTS`` as conftest.py writes it (read, not imported: tests/ has a conftest of its own)."""
    tree = ast.parse((ROOT / "conftest.py").read_text(encoding="utf-8"))
    for node in tree.body:
        if isinstance(node, ast.Assign) and [t.id for t in node.targets] == ["SLOW_DOCTESTS"]:
            return frozenset(ast.literal_eval(node.value.args[0]))
    raise AssertionError("conftest.py defines no SLOW_DOCTESTS")


def test_every_slow_doctest_is_a_docstring_with_examples():
    """A renamed module or function, or a moved example, would leave a name that matches nothing, and its doctest
    in the fast loop."""
    names = slow_doctests()
    assert names
    for node_id in names:
        path, name = node_id.split("::")
        module = path.removesuffix(".py").replace("/", ".")
        assert name == module or name.startswith(module + "."), node_id
        node = ast.parse((ROOT / path).read_text(encoding="utf-8"))
        for part in name.removeprefix(module).split(".")[1:]:  # a function or class of the module, by name
            node = next((n for n in node.body if getattr(n, "name", None) == part), None)
            assert node is not None, f"{node_id}: {path} has no {part}"
        examples = doctest.DocTestParser().get_examples(ast.get_docstring(node) or "")
        assert examples, f"{node_id}: the docstring has no >>> example"


def chapter_order() -> tuple:
    """``CHAPTER_ORDER`` as conftest.py writes it."""
    tree = ast.parse((ROOT / "conftest.py").read_text(encoding="utf-8"))
    for node in tree.body:
        target = getattr(node, "target", None) or (node.targets[0] if isinstance(node, ast.Assign) else None)
        if getattr(target, "id", None) == "CHAPTER_ORDER":
            return ast.literal_eval(node.value)
    raise AssertionError("conftest.py defines no CHAPTER_ORDER")


def test_the_chapter_order_lists_every_chapter_once():
    """The order in which the two workers take the chapters (heaviest first): a new or renamed chapter left out
    would run after the others, where a heavy one keeps one worker busy while the other has nothing to do."""
    order = chapter_order()
    chapters = sorted(p.stem for p in (ROOT / "book").glob("*.md")
                      if "jupytext:" in p.read_text(encoding="utf-8")[:400])
    assert sorted(order) == chapters, ("add each chapter to conftest.py's CHAPTER_ORDER, by its measured time",
                                       sorted(set(chapters) - set(order)), sorted(set(order) - set(chapters)))
