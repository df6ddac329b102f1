"""The figures: learning curves (`curves`), the attention picture of the paper's Figure 4
(`attention`), and a greedy episode drawn as a GIF or that picture (`episode`).

Every figure is drawn with matplotlib's object API (`matplotlib.figure.Figure`), never pyplot:
drawing one selects no backend and leaves no open figure, so a notebook that imports jaxja
keeps its own matplotlib settings.
"""
