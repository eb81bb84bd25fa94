"""Backend-neutral formulas (screw algebra, small linear algebra) written once for SymPy, CasADi and NumPy.

derive/ runs them on SymPy symbols to generate the evaluators; the runtime runs the
same text on NumPy arrays (the generic engine, the consistency checks).  Imports
only the leaves (:mod:`parakin.errors`, :mod:`parakin.inputs`).
"""
