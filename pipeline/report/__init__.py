"""`hv report`: figures, the paper's tables and the Markdown report, read from stores."""
