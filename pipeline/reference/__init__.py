"""Reference text: the registry of the results' quantities, the words (vocabulary), the paper (citation, studies,
claims), the data dictionary and the page it writes."""
