"""The Django side of the browser pages: their settings, the built front-end's assets and what
each page is told about its user and the map (the pages themselves are frontend/)."""
