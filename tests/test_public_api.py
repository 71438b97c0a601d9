"""Every public class and function of the package has a docstring."""

import importlib
import inspect
import pkgutil

import hiercontrol


def public_objects():
    for mod_info in pkgutil.walk_packages(hiercontrol.__path__, "hiercontrol."):
        mod = importlib.import_module(mod_info.name)
        for name, obj in vars(mod).items():
            if name.startswith("_") or getattr(obj, "__module__", None) != mod.__name__:
                continue
            if inspect.isclass(obj) or inspect.isfunction(obj):
                yield f"{mod.__name__}.{name}", obj


def test_public_api_is_documented():
    def own_doc(obj) -> str:
        doc = obj.__dict__.get("__doc__") if inspect.isclass(obj) else obj.__doc__
        # dataclasses without a docstring get their signature as __doc__
        return "" if not doc or doc.startswith(f"{obj.__name__}(") else doc

    missing = [name for name, obj in public_objects() if not own_doc(obj)]
    assert not missing, f"undocumented: {missing}"
