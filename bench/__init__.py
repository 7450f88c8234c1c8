"""Benchmarks and harnesses of qrreader, a package so that its modules import each other absolutely
(``from bench import datasets``); run them from the repository root as ``python -m bench.<module>``."""
