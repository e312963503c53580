"""The wheel-controller wire protocol (ODrive CAN Simple subset), shared by host and firmware."""
