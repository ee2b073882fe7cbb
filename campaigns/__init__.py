"""chicane.campaigns: campaign files, workers, reports and the `chicane` command line."""

__all__: list[str] = []
