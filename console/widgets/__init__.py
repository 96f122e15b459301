"""The console's panels, one widget each, and `view` (what they show, from the domain objects)."""
