"""What crosses between robots and actuators: graphs, delays, sampling/hold, quantizers, event triggers."""
