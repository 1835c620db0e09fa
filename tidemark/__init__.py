"""Project-wide pieces that belong to no single part of the fleet."""
