"""Controllers on the SDC form: Riccati kernels, the power series, Bryson's weights, the controller kinds."""
