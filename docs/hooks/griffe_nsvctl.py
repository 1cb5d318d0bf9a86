"""Griffe extension of the API pages: what griffe, reading the sources without importing
them, does not see by itself.

* A ``#:`` comment above an assignment (the Sphinx form nsvctl's constants are documented
  with) is that attribute's docstring, as a string after the assignment would be.
* A module-level assignment of several names at once (``TABLE_H0, TABLE_DH = 0.0, 10.0``),
  which griffe leaves out, gives each name an attribute, documented by the string after
  the assignment (or the ``#:`` comment above it), as a single assignment would be.
* The names ``import nsvctl`` provides (the table ``_API`` of ``nsvctl/__init__.py``, bound
  on first use) are aliases of the package ``nsvctl`` (listed in its
  ``extra["nsvctl"]["public"]``: name -> the module defining it),
  so that ``nsvctl.simulate`` is a name of the site (an anchor, a cross-reference target,
  an entry of its inventory); ``docs/hooks/api.py`` shows them under that name.
"""

import ast
from inspect import cleandoc

import griffe


def _comment_above(attr, code):
    """The text of the ``#:`` lines just above ``attr``'s assignment in ``code`` (its
    module's source), or None."""
    if not attr.lineno or not code:
        return None
    lines = code.splitlines()
    text = []
    number = attr.lineno - 2  # the line above, 0-based
    while number >= 0 and lines[number].lstrip().startswith("#:"):
        text.insert(0, lines[number].lstrip()[2:].strip())
        number -= 1
    return "\n".join(text) or None


def public_api(pkg):
    """``{name: path of its definition}`` of the package's ``_API`` table (read, not run)."""
    for statement in ast.parse(pkg.filepath.read_text()).body:
        if (
            isinstance(statement, ast.Assign)
            and len(statement.targets) == 1
            and getattr(statement.targets[0], "id", None) == "_API"
        ):
            table = ast.literal_eval(statement.value)
            return {name: f"{module}.{name}" for module, names in table.items() for name in names}
    return {}


def _unpacked(statement):
    """``[(name, value source)]`` of a module-level ``a, b = x, y`` (or ``a, b = f()``)."""
    target = statement.targets[0] if len(statement.targets) == 1 else None
    if not (isinstance(target, ast.Tuple) and all(isinstance(e, ast.Name) for e in target.elts)):
        return []
    values = (
        statement.value.elts
        if (
            isinstance(statement.value, ast.Tuple) and len(statement.value.elts) == len(target.elts)
        )
        else None
    )
    return [
        (e.id, ast.unparse(values[i]) if values else f"{ast.unparse(statement.value)}[{i}]")
        for i, e in enumerate(target.elts)
    ]


class NsvctlAPI(griffe.Extension):
    """The ``#:`` comments as docstrings, the names of a tuple assignment as attributes, the
    names of ``nsvctl`` as its aliases."""

    def on_module_members(self, *, node, mod, agent, **kwargs):
        """Add an attribute for each name of a module-level tuple assignment."""
        body = getattr(node, "body", [])
        code = getattr(agent, "code", None)
        for position, statement in enumerate(body):
            if not isinstance(statement, ast.Assign):
                continue
            following = body[position + 1] if position + 1 < len(body) else None
            text = (
                following.value.value
                if isinstance(following, ast.Expr)
                and isinstance(following.value, ast.Constant)
                and isinstance(following.value.value, str)
                else None
            )
            for name, value in _unpacked(statement):
                if name in mod.members:
                    continue
                attr = griffe.Attribute(
                    name, value=value, lineno=statement.lineno, endlineno=statement.end_lineno
                )
                attr.labels.add("module-attribute")
                mod.set_member(name, attr)
                doc = text or _comment_above(attr, code)
                if doc:
                    attr.docstring = griffe.Docstring(
                        cleandoc(doc),
                        lineno=statement.lineno,
                        parent=attr,
                        parser=agent.docstring_parser,
                        parser_options=agent.docstring_options,
                    )

    def on_attribute_instance(self, *, node, attr, agent, **kwargs):
        """Give an attribute without a docstring the ``#:`` comment above it."""
        if attr.docstring is None and (text := _comment_above(attr, getattr(agent, "code", None))):
            attr.docstring = griffe.Docstring(
                text,
                lineno=attr.lineno,
                parent=attr,
                parser=agent.docstring_parser,
                parser_options=agent.docstring_options,
            )

    def on_package(self, *, pkg, loader, **kwargs):
        """Bind the public names of ``nsvctl`` as aliases of their definitions."""
        if pkg.name != "nsvctl":
            return
        for name, path in public_api(pkg).items():
            try:
                target = loader.modules_collection[path]
            except KeyError:  # bound at run time only (not an assignment griffe reads)
                continue
            if name not in pkg.members:
                pkg.set_member(name, griffe.Alias(name, target, parent=pkg))
                pkg.extra["nsvctl"].setdefault("public", {})[name] = target.parent.path
