"""Maps the top-level folders onto the one ``touchstack`` import namespace.

``drivers/`` installs as ``touchstack.drivers`` and so on; nothing is installed under a bare ``drivers`` or ``control``
name, which belong to other PyPI projects. ``touchstack`` itself is an implicit namespace package.
"""

from setuptools import find_packages, setup

LAYERS = ("drivers", "emulators", "control", "perception", "apps")

package_dir: dict[str, str] = {}
packages: list[str] = []
for layer in LAYERS:
    for sub in [""] + find_packages(where=layer):
        name = f"touchstack.{layer}" + (f".{sub}" if sub else "")
        packages.append(name)
        package_dir[name] = layer + ("/" + sub.replace(".", "/") if sub else "")

setup(packages=packages, package_dir=package_dir)
