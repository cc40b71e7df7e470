"""Networks, LightningModules, losses and metrics of RS correction."""
