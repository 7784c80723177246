"""Monte Carlo robustness sweeps on Dask: the sweep file (:mod:`~.config`), the
disturbance (:mod:`~.disturbance`), one sample on a worker (:mod:`~.sample`), the
results table (:mod:`~.table`), the driver (:mod:`~.runner`), the local cluster's
worker processes (:mod:`~.workers`, :mod:`~.worker_preload`) and the README's
mass-error study (:mod:`~.study`). The example sweeps are the ``*.toml`` files here."""
