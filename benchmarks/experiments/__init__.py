"""The experiments of ``benchmarks.reproduce``, one module per part of the paper."""
