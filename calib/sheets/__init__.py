"""The words of each method's derivation (titles, LaTeX, notes), one sheet per method."""
