"""Render jobs: admission (the cost model), their models, durable state (SQLite), artifacts,
retention, and the runner on Dask.

Import the modules themselves (``service.jobs.admission``, ``service.jobs.runner``): the
package does not import them, so that pricing a drag on the command line does not load Dask.
"""
