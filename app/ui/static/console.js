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
