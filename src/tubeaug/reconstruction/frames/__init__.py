"""Image-based rendering: policy views warped from the demonstration's own frames through the
reconstruction's depth."""
