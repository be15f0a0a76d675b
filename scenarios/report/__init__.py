"""Reports people read: ``report.html`` of a run and ``index.html`` of a suite, self-contained pages."""
