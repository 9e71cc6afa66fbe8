"""The one error of glory_bag (no rclpy)."""


class BagError(Exception):
    """A bag that cannot be read or written; the message names the file and what is wrong."""
