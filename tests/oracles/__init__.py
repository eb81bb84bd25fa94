"""Peer-library oracles for parakin's tests and benchmarks.

Nothing in this package uses parakin's Jacobians, Hessians or screws: each
oracle rebuilds its mechanism from the geometry alone in another library, so
agreement with parakin is evidence.
"""
