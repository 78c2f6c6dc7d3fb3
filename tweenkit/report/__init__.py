"""Reports of completed clips: the JSON records (completion) and the page of pictures (html)."""
