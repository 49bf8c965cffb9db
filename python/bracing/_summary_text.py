"""Placeholder: replaced when the summary crosses through serde."""


class SummaryText:
    pass
