"""``srcdob codegen``: the tuned controllers as a C99 library for the drive, and its proof.

:func:`generate_library` writes the designs of a gain table (the table's controller with its
rows and schedules, and the baseline of its comparison) as C99 source printed from the
controller's block description (:func:`srcdob.digital.controller_program`), the one that
margins, tables and simulations analyse; :class:`srcdob.runtime.DriveController` steps the
same description in Python, bit for bit what the ``double`` build computes. See
:mod:`srcdob.reports.codegen.library` for the files.
"""

from __future__ import annotations

from srcdob.reports.codegen.designs import Design, DesignRow, designs_of
from srcdob.reports.codegen.library import Library, generate

__all__ = ["Design", "DesignRow", "Library", "designs_of", "generate"]
