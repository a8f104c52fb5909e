"""Vehicle dynamics: the nonlinear multirotor (batched) and the expert's linear model."""
