"""The output layer: everything that turns result objects into files — figures
(:mod:`.figures`), the stage writers (:mod:`.outputs`), the gain-table writers
(:mod:`.gain_tables`), the design report (:mod:`.report`), the derivation documents
(:mod:`.maths`, :mod:`.document`), the identification outputs (:mod:`.fit_outputs`) and the
sweep and robot summaries (:mod:`.sweep`, :mod:`.robot`). Imported as ``srcdob.reports``;
nothing here computes a design."""
