// The console's only script besides htmx (the Content-Security-Policy allows no inline code):
// clear the message area before each htmx request; ask before a form marked data-confirm is sent.
document.addEventListener("htmx:beforeRequest", () => {
  const flash = document.getElementById("flash");
  if (flash) flash.replaceChildren();
});
document.addEventListener("submit", (event) => {
  const message = event.target.getAttribute && event.target.getAttribute("data-confirm");
  if (message && !window.confirm(message)) event.preventDefault();
}, true);
// A search replaces the table, not the page: banners about the last action (data-transient) go.
document.addEventListener("htmx:beforeRequest", () => {
  document.querySelectorAll("[data-transient]").forEach((e) => e.remove());
});
// An input's own rule (data-rule) as the browser's message, instead of "match the requested format".
document.addEventListener("invalid", (event) => {
  const input = event.target;
  if (input.dataset && input.dataset.rule && input.validity.patternMismatch) {
    input.setCustomValidity("Pool names: " + input.dataset.rule + ".");
  }
}, true);
document.addEventListener("input", (event) => {
  if (event.target.dataset && event.target.dataset.rule) event.target.setCustomValidity("");
});
// A "select all" box (data-check-all="NAME") ticks or clears every checkbox named NAME.
document.addEventListener("change", (event) => {
  const name = event.target.dataset && event.target.dataset.checkAll;
  if (!name) return;
  document.querySelectorAll(`input[type=checkbox][name="${name}"]`).forEach((box) => {
    box.checked = event.target.checked;
  });
});
