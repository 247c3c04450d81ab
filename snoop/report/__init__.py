"""*Report*: terminal summaries, PAT-M style listings, histories, comparisons, HTML."""
