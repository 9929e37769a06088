"""The gymnasium environment; importing explorenav registers ExploreNav-v0."""
