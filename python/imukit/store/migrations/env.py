"""Alembic environment of the calibration store.

Run only through :mod:`imukit.store.engine`, which hands over an open
connection in ``config.attributes["connection"]`` (the store never reads an
``alembic.ini``; the migrations ship inside the package and run from a wheel).
"""

from __future__ import annotations

from alembic import context

from imukit.store.schema import metadata

connection = context.config.attributes["connection"]
context.configure(connection=connection, target_metadata=metadata, render_as_batch=True)
with context.begin_transaction():
    context.run_migrations()
