"""What the payload frame must do: paths and timing laws, a wheeled base's motion, the
desired joint motion."""
