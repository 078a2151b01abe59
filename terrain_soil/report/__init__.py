"""Result log, summary, CSV and plots of a run (matplotlib only here, imported lazily)."""
