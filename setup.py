"""Package discovery for the folder layout of DESIGN.md (everything else is in pyproject.toml).

``plugins/`` and ``problems/`` install as ``qvision.plugins`` and ``qvision.problems``;
every subpackage under them is found here, so adding a family edits no shared list.
"""

from setuptools import find_packages, setup

ROOTS = {"qvision": "qvision", "qvision.plugins": "plugins", "qvision.problems": "problems"}

packages = []
for package, folder in ROOTS.items():
    packages.append(package)
    packages += [f"{package}.{sub}" for sub in find_packages(where=folder)]

setup(packages=packages)
