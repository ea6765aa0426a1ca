"""What a person reads: figures, the meshcat playback, the HTML report."""
