"""Report building, templates and figures: imported as ``srcdob.reports``."""
