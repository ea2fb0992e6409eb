"""One-off investigations: each answered one question, and its numbers are in ``benchmarks/RESULTS.md``
(``benchmarks/ad_hoc/README.md`` lists them). Run as ``python -m benchmarks.ad_hoc.<name>`` from the
repository root."""
