"""rl-zoo's Python notation for keyword arguments in YAML files, read as data, never run as code.

rl-baselines3-zoo writes ``policy_kwargs: "dict(net_arch=[64, 64], activation_fn=nn.ReLU)"`` and evaluates the
string with Python's ``eval``. A hyperparameter file is something people share, so this module reads the same
notation without evaluating anything: :func:`parse_kwargs` walks the string's syntax tree and accepts only

- literals: numbers (with a sign), strings, ``True``, ``False``, ``None``, lists, tuples and ``{...}`` dicts with
  literal keys;
- ``dict(key=value, ...)`` with keyword arguments only (the one call there is);
- names of classes in a registry (:data:`NAMED_CLASSES`): torch's activation functions (``nn.ReLU``,
  ``th.nn.Tanh``, ``torch.nn.ELU``, ...), torch's optimisers (``th.optim.Adam``, ...), SB3's ``RMSpropTFLike``
  and features extractors (``NatureCNN``, ...), the package's own (``MinAtarCNN``), and whatever
  :func:`register_class` adds. A name is looked up whole (``th.optim.Adam`` is one key): no attribute of
  anything is ever read.

Everything else (any other call, an attribute chain outside the registry, a lambda, a comprehension, an
operator, an f-string) is refused with a ``ValueError`` that names what was met and what is accepted. The input
is also bounded: at most :data:`MAX_LENGTH` characters and :data:`MAX_DEPTH` levels of nesting.
"""

from __future__ import annotations

import ast
import difflib
from typing import Any

#: Longest string accepted (characters): rl-zoo's longest ``policy_kwargs`` is a few hundred
MAX_LENGTH = 2_000
#: Deepest nesting of lists, tuples, dicts and ``dict(...)`` accepted
MAX_DEPTH = 10

#: Name -> class: what a hyperparameter string may name. Filled on first use (it imports torch and SB3)
NAMED_CLASSES: dict[str, type] = {}
_USER_CLASSES: dict[str, type] = {}

ACCEPTED = (
    "literals (numbers, strings, True/False/None, lists, tuples, {...} with literal keys), dict(key=value, ...), "
    "and class names of the registry (torch.nn activations such as nn.ReLU, torch.optim optimisers such as "
    "th.optim.Adam, RMSpropTFLike, features extractors such as NatureCNN or MinAtarCNN; "
    "sb3_noisy_a3c.common.notation.register_class adds your own)"
)


def _prefixed(names: dict[str, type], prefixes: tuple[str, ...]) -> dict[str, type]:
    return {f"{prefix}{name}": cls for name, cls in names.items() for prefix in prefixes}


def named_classes() -> dict[str, type]:
    """
    The registry: every class name a hyperparameter string may use, with the class it stands for.

    Activations are named as rl-zoo's files do, ``nn.X``, ``th.nn.X`` or ``torch.nn.X``; optimisers ``th.optim.X``
    or ``torch.optim.X``; SB3's and the package's classes by their own names.
    """
    if not NAMED_CLASSES:
        import torch
        from stable_baselines3.common import torch_layers
        from stable_baselines3.common.sb2_compat.rmsprop_tf_like import RMSpropTFLike
        from torch import nn

        from sb3_noisy_a3c.common.torch_layers import MinAtarCNN

        activations = {name: getattr(nn.modules.activation, name) for name in nn.modules.activation.__all__}
        activations["Identity"] = nn.Identity
        optimisers = {
            name: cls
            for name, cls in vars(torch.optim).items()
            if isinstance(cls, type) and issubclass(cls, torch.optim.Optimizer) and cls is not torch.optim.Optimizer
        }
        extractors = {
            name: cls
            for name, cls in vars(torch_layers).items()
            if isinstance(cls, type) and issubclass(cls, torch_layers.BaseFeaturesExtractor)
        }
        NAMED_CLASSES.update(_prefixed(activations, ("nn.", "th.nn.", "torch.nn.")))
        NAMED_CLASSES.update(_prefixed(optimisers, ("th.optim.", "torch.optim.")))
        NAMED_CLASSES.update({"RMSpropTFLike": RMSpropTFLike, "MinAtarCNN": MinAtarCNN, **extractors})
    return {**NAMED_CLASSES, **_USER_CLASSES}


def register_class(name: str, cls: type) -> None:
    """
    Let hyperparameter strings name a class of your own, e.g. a features extractor:
    ``register_class("MyCNN", MyCNN)``, then ``policy_kwargs: "dict(features_extractor_class=MyCNN)"``.

    :param name: The name as the YAML file writes it: identifiers joined by dots (``my_pkg.MyCNN``)
    :param cls: The class (a class, not a function: a string names things, it never calls them)
    :raises ValueError: A name that is not a dotted identifier, or something that is not a class
    """
    if not isinstance(name, str) or not name or not all(part.isidentifier() for part in name.split(".")):
        raise ValueError(f"register_class: the name must be identifiers joined by dots, got {name!r}")
    if not isinstance(cls, type):
        raise ValueError(f"register_class: {name!r} must name a class, got {type(cls).__name__} {cls!r}")
    _USER_CLASSES[name] = cls


def _dotted(node: ast.expr) -> str | None:
    """``th.optim.Adam`` -> ``"th.optim.Adam"``; None for anything but names joined by dots."""
    parts: list[str] = []
    while isinstance(node, ast.Attribute):
        parts.append(node.attr)
        node = node.value
    if not isinstance(node, ast.Name):
        return None
    parts.append(node.id)
    return ".".join(reversed(parts))


_WHAT = {
    ast.Lambda: "a lambda",
    ast.ListComp: "a comprehension",
    ast.SetComp: "a comprehension",
    ast.DictComp: "a comprehension",
    ast.GeneratorExp: "a generator expression",
    ast.BinOp: "an operator",
    ast.BoolOp: "an operator",
    ast.Compare: "a comparison",
    ast.Subscript: "a subscript",
    ast.JoinedStr: "an f-string",
    ast.Starred: "a starred expression",
    ast.IfExp: "a conditional expression",
    ast.NamedExpr: "an assignment expression",
    ast.Set: "a set",
    ast.Await: "an await",
}


class _Reader:
    def __init__(self, key: str, text: str, names: dict[str, type]) -> None:
        self.key, self.text, self.names = key, text, names

    def refuse(self, what: str) -> ValueError:
        return ValueError(f"{self.key}: {what} is not accepted in {self.text!r}; accepted: {ACCEPTED}")

    def value(self, node: ast.expr, depth: int) -> Any:
        if depth > MAX_DEPTH:
            raise ValueError(f"{self.key}: nested deeper than {MAX_DEPTH} levels in {self.text[:80]!r}...")
        if isinstance(node, ast.Constant):
            if isinstance(node.value, (bytes, complex)) or node.value is Ellipsis:
                raise self.refuse(f"the constant {node.value!r}")
            return node.value
        if isinstance(node, ast.UnaryOp) and isinstance(node.op, (ast.USub, ast.UAdd)):
            operand = node.operand
            number = operand.value if isinstance(operand, ast.Constant) else None
            if isinstance(number, (int, float)) and not isinstance(number, bool):
                return -number if isinstance(node.op, ast.USub) else number
            raise self.refuse("a sign before something that is not a number")
        if isinstance(node, (ast.List, ast.Tuple)):
            items = [self.value(item, depth + 1) for item in node.elts]
            return items if isinstance(node, ast.List) else tuple(items)
        if isinstance(node, ast.Dict):
            out: dict[Any, Any] = {}
            for key, item in zip(node.keys, node.values, strict=True):
                if key is None:
                    raise self.refuse("'**' unpacking")
                if not isinstance(key, ast.Constant) or isinstance(key.value, (bytes, complex)):
                    raise self.refuse("a dict key that is not a literal")
                out[key.value] = self.value(item, depth + 1)
            return out
        if isinstance(node, ast.Call):
            called = _dotted(node.func)
            if called != "dict":
                raise self.refuse(f"a call of {called or ast.unparse(node.func)!r}")
            if node.args or any(kw.arg is None for kw in node.keywords):
                raise self.refuse("dict(...) with positional arguments or '**'")
            return {kw.arg: self.value(kw.value, depth + 1) for kw in node.keywords}
        if isinstance(node, (ast.Name, ast.Attribute)):
            name = _dotted(node)
            if name is None:
                raise self.refuse(f"the attribute {ast.unparse(node)!r}")
            if name not in self.names:
                close = difflib.get_close_matches(name, self.names, n=3)
                hint = f" (did you mean {', '.join(close)}?)" if close else ""
                raise ValueError(
                    f"{self.key}: the name {name!r} is not in the registry{hint}, in {self.text!r}; accepted: {ACCEPTED}"
                )
            return self.names[name]
        raise self.refuse(_WHAT.get(type(node), f"a {type(node).__name__} expression"))


def parse_kwargs(key: str, text: str) -> Any:
    """
    Read rl-zoo's notation (``"dict(net_arch=[64], activation_fn=nn.ReLU)"``) as data.

    :param key: The hyperparameter's name, for error messages
    :param text: The string from the YAML file
    :return: The value it writes: a dict for ``dict(...)`` or ``{...}``, else the literal or class
    :raises ValueError: Anything outside the notation (see the module's docstring), naming what it met
    """
    if not isinstance(text, str):
        raise ValueError(f"{key}: expected a string of rl-zoo's notation, got {type(text).__name__}")
    if len(text) > MAX_LENGTH:
        raise ValueError(f"{key}: {len(text)} characters, longer than the {MAX_LENGTH} accepted: {text[:80]!r}...")
    try:
        tree = ast.parse(text.strip(), mode="eval")
    except SyntaxError as exc:
        raise ValueError(f"{key}: cannot parse {text!r}: {exc.msg}") from None
    except (RecursionError, MemoryError):  # nesting the parser itself cannot hold
        raise ValueError(f"{key}: nested deeper than {MAX_DEPTH} levels in {text[:80]!r}...") from None
    return _Reader(key, text, named_classes()).value(tree.body, 0)


__all__ = ["ACCEPTED", "MAX_DEPTH", "MAX_LENGTH", "named_classes", "parse_kwargs", "register_class"]
