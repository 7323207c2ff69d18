"""The Alembic scripts live at the top level (migrations/) and ship inside the package as
app.store.migrations, where app/store/migrate.py finds them in an installed wheel. The rest of
the build is pyproject.toml's. Namespace packages, as pyproject's `packages.find` had: app/seeds,
app/ui/templates and the like hold data files only."""

from setuptools import find_namespace_packages, setup

setup(
    packages=[*find_namespace_packages(include=["app", "app.*"]), "app.store.migrations",
              "app.store.migrations.versions"],
    package_dir={"app.store.migrations": "migrations"},
)
