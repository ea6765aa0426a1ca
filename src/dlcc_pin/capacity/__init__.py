"""The DLCC: the constraints, the open-loop bounds, the search, the sensitivities."""
