"""The program: what every problem compiles to and every solver reads.

:mod:`.binary_program` holds the class (its data and checks), with what it says of samples
(:mod:`.evaluation`), its penalties (:mod:`.penalties`) and its dimod views
(:mod:`.conversions`); :mod:`.builder` assembles one, :mod:`.slack` encodes inequality rows
as equalities, :mod:`.spaces` enumerates feasible sets, :mod:`.chain` declares chain
problems, and :mod:`.formats` reads and writes model files. Nothing here knows a solver.
"""

from qvision.program.binary_program import BinaryProgram, Multipliers, columns_of

__all__ = ["BinaryProgram", "Multipliers", "columns_of"]
